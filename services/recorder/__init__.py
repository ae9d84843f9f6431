"""Recorder: every `myolink/**` message into MCAP (DESIGN §7)."""
