"""Replay: publish a myolink MCAP recording back on the same keys with its original timing."""
