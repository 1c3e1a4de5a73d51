"""Board links: transports (serial_for_url), the board session, the live pipeline and daemon loop."""
