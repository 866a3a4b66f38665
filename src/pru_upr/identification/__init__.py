"""Dynamic parameter identification of the 2PRU-UPR (issue 14)."""
