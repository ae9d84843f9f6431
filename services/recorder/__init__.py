"""Recorder: every `myolink/**` message into MCAP (docs/architecture.md, "Recording")."""
