"""Load generator: a stand-in source that publishes numbered probes at a fixed rate."""
