"""The applications: daemon, replay, player, and the terminal views (status line, live table, watch)."""
