"""Frame, round and dataset types; the folder dataset format."""
