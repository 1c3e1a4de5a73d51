from capskin.cli import main

raise SystemExit(main())
