"""Named, runnable scenarios."""
