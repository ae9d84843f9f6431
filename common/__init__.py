"""Code shared by every myolink service: messages, keys, bus, runtime, recording tools."""
