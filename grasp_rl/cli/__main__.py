"""`python -m grasp_rl.cli`: the same as the `grasp-rl` command."""

from grasp_rl.cli import main

main()
