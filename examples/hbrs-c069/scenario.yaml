# The metric baseline on a real SLAM map: the Hochschule Bonn-Rhein-Sieg @Home lab (C069),
# with the lab's own navigation goals as places. The map is read from ../shared/data beside
# the project checkout (see that folder's SOURCES.md); it is not part of toponav.
# Only the goals that lie on free cells with room for the robot, in the part of the lab
# the map connects, are used.
name: hbrs-c069
description: real SLAM map of a lab, prior = world (navigation_goals.yaml as places)
world: {map: ../../../shared/data/hbrs-brsu-c069/map.yaml}
prior: {kind: grid, map: ../../../shared/data/hbrs-brsu-c069/map.yaml}
places:
  table:            {prior: [0.202, -0.065], world: [0.202, -0.065]}
  observation_pose: {prior: [-0.386269, -0.149052], world: [-0.386269, -0.149052]}
  inspection_area:  {prior: [1.736851, -1.852319], world: [1.736851, -1.852319]}
  spot_4:           {prior: [4.238, -1.575], world: [4.238, -1.575]}
start: {place: table, theta: -0.03}
tasks: [spot_4, observation_pose, inspection_area, table, spot_4]
method: metric
robot: {radius: 0.2, max_speed: 0.5, lidar: {beams: 360, fov_deg: 270, max_range: 10.0}}
trials: 4
limits: {time_per_task_s: 120}
success_radius: 0.3
