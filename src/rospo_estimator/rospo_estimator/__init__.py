"""rospo: decentralized estimation of an unknown planar load pushed by a team of robots."""
