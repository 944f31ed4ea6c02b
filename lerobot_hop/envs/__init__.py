"""HOP's evaluation tasks in MuJoCo as gymnasium envs and LeRobot env types, with scripted experts.

Modules: `base` (shared stepping, observations, rendering), `grasp_lift`, `lift_throw`,
`open_cabinet` (scene + task per file), `objects` (YCB bodies), `ik` and `experts` (privileged
scripted demos), `record` (demos -> LeRobotDataset), `configs` (LeRobot/gym registration; imported
by `lerobot_hop` itself, so neither it nor this file imports the env modules).
"""
