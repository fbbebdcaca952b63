"""What every layer uses: errors, shipped paths, pose conventions, atomic writes, config I/O,
the checkpoint format and Ctrl-C handling. Imports nothing else of the package."""
