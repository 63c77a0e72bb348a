"""Decentralized controllers: the protocol, the APF, each robot's sensing, the GFS, files."""
