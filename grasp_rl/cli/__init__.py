"""Command-line interface. Importing the command modules registers their subcommands."""

import grasp_rl.cli.batch_cmd  # noqa: F401  (register commands)
import grasp_rl.cli.export_cmd  # noqa: F401  (register commands)
import grasp_rl.cli.pretrain_cmd  # noqa: F401  (register commands)
import grasp_rl.cli.replay_cmd  # noqa: F401  (register commands)
import grasp_rl.cli.verify_cmd  # noqa: F401  (register commands)
from grasp_rl.cli import grasp_cmd, objects_cmd, train_cmd  # noqa: F401  (register commands)
from grasp_rl.cli.app import app, main

__all__ = ["app", "main"]
