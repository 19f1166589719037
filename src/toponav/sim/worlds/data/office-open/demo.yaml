name: office-open-demo
description: '46 x 30 m office: open-plan cubicles and a breakout zone, rooms along two corridors'
world: {map: world.yaml}
prior: {kind: grid, map: world.yaml}
places:
  lobby:
    prior: [4.0, 2.5]
    world: [4.0, 2.5]
  open-plan-west:
    prior: [1.05, 13.0]
    world: [1.05, 13.0]
  open-plan-centre:
    prior: [10.5, 13.0]
    world: [10.5, 13.0]
  open-plan-east:
    prior: [20.0, 13.0]
    world: [20.0, 13.0]
  open-plan-south:
    prior: [15.0, 6.0]
    world: [15.0, 6.0]
  open-plan-north:
    prior: [15.0, 20.0]
    world: [15.0, 20.0]
  corridor-north:
    prior: [18.0, 23.5]
    world: [18.0, 23.5]
  corridor-east-north-end:
    prior: [37.0, 29.0]
    world: [37.0, 29.0]
  corridor-east-south-end:
    prior: [37.0, 1.0]
    world: [37.0, 1.0]
  office-101:
    prior: [2.2, 27.25]
    world: [2.2, 27.25]
  office-102:
    prior: [6.4, 27.25]
    world: [6.4, 27.25]
  office-103:
    prior: [10.55, 27.25]
    world: [10.55, 27.25]
  meeting-a:
    prior: [14.5, 25.9]
    world: [14.5, 25.9]
  lab-1:
    prior: [20.7, 27.25]
    world: [20.7, 27.25]
  office-104:
    prior: [25.45, 27.25]
    world: [25.45, 27.25]
  meeting-b:
    prior: [29.05, 25.9]
    world: [29.05, 25.9]
  office-105:
    prior: [34.0, 27.25]
    world: [34.0, 27.25]
  office-106:
    prior: [42.0, 2.05]
    world: [42.0, 2.05]
  lab-2:
    prior: [42.0, 6.75]
    world: [42.0, 6.75]
  storage-1:
    prior: [42.0, 11.7]
    world: [42.0, 11.7]
  office-107:
    prior: [42.0, 16.75]
    world: [42.0, 16.75]
  storage-2:
    prior: [42.0, 21.65]
    world: [42.0, 21.65]
  office-108:
    prior: [42.0, 26.9]
    world: [42.0, 26.9]
  copy-room:
    prior: [10.35, 2.5]
    world: [10.35, 2.5]
  restroom-men:
    prior: [15.0, 2.5]
    world: [15.0, 2.5]
  storage-3:
    prior: [19.65, 2.5]
    world: [19.65, 2.5]
  restroom-women:
    prior: [24.35, 2.5]
    world: [24.35, 2.5]
  kitchen:
    prior: [29.0, 2.5]
    world: [29.0, 2.5]
  office-109:
    prior: [33.65, 2.5]
    world: [33.65, 2.5]
  breakout:
    prior: [32.3, 13.0]
    world: [32.3, 13.0]
start: {place: lobby, theta: 0.0}
tasks: [office-108, open-plan-west, office-106]
method: metric
robot:
  radius: 0.25
  max_speed: 0.6
  lidar: {beams: 360, fov_deg: 270, max_range: 10.0}
trials: 2
limits: {time_per_task_s: 300}
success_radius: 0.5
