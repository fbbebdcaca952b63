"""Rerun recordings of training runs and the review of grasp sets.

- `grasp_rl.viz.paths`: entity paths and timeline names (one place);
- `grasp_rl.viz.style`: colours and the verification and outcome classes they show;
- `grasp_rl.viz.geometry`: hand geoms as meshes posed by MuJoCo kinematics, cones, arrows;
- `grasp_rl.viz.framing`: each grasp's framing camera, overview cameras, gripper markers;
- `grasp_rl.viz.motion`: a grasp's verification recorded state by state (`record_motion`);
- `grasp_rl.viz.rerun_log`: the only package that imports Rerun: writing recordings
  (`recording`: `SceneRecording`), blueprints (`blueprints`) and reading them back
  (`reading`: `read_recording`, `read_rows`);
- `grasp_rl.viz.training_log`: `TrainingLogger`, the episode hook behind DIR/train.rrd;
- `grasp_rl.viz.replay`: `write_replay`, the `grasp`-timeline review of a grasp set;
- `grasp_rl.viz.motion_log`: the grasps in motion of a replay, on the `motion` timeline;
- `grasp_rl.viz.viewer`: the web viewer on 127.0.0.1 (`WebViewer`) and the native viewer.

Importing this package does not import Rerun; the modules that need it load it when used.
"""
