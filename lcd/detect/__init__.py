"""Change detector: Siamese CSCD-style network, training and feature cache."""
