"""Training and benchmark runs and their run folders."""
