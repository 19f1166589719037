name: office-loop-demo
description: '44 x 26 m office: corridor loop with rooms outside and a service core inside'
world: {map: world.yaml}
prior: {kind: grid, map: world.yaml}
places:
  lobby:
    prior: [23.5, 3.0]
    world: [23.5, 3.0]
  corridor-southwest:
    prior: [7.0, 7.0]
    world: [7.0, 7.0]
  corridor-southeast:
    prior: [37.0, 7.0]
    world: [37.0, 7.0]
  corridor-northeast:
    prior: [37.0, 19.0]
    world: [37.0, 19.0]
  corridor-northwest:
    prior: [7.0, 19.0]
    world: [7.0, 19.0]
  meeting-a:
    prior: [8.9, 4.6]
    world: [8.9, 4.6]
  meeting-b:
    prior: [13.45, 4.6]
    world: [13.45, 4.6]
  storage-1:
    prior: [17.8, 3.0]
    world: [17.8, 3.0]
  office-101:
    prior: [29.95, 3.0]
    world: [29.95, 3.0]
  office-102:
    prior: [35.45, 3.0]
    world: [35.45, 3.0]
  office-103:
    prior: [9.2, 23.0]
    world: [9.2, 23.0]
  office-104:
    prior: [15.6, 23.0]
    world: [15.6, 23.0]
  meeting-c:
    prior: [24.2, 21.4]
    world: [24.2, 21.4]
  meeting-d:
    prior: [29.85, 21.4]
    world: [29.85, 21.4]
  office-105:
    prior: [34.8, 23.0]
    world: [34.8, 23.0]
  lab-1:
    prior: [3.0, 4.6]
    world: [3.0, 4.6]
  office-106:
    prior: [3.0, 10.85]
    world: [3.0, 10.85]
  office-107:
    prior: [3.0, 14.6]
    world: [3.0, 14.6]
  meeting-e:
    prior: [4.6, 19.05]
    world: [4.6, 19.05]
  office-108:
    prior: [41.0, 4.6]
    world: [41.0, 4.6]
  lab-2:
    prior: [41.0, 11.1]
    world: [41.0, 11.1]
  office-109:
    prior: [41.0, 14.8]
    world: [41.0, 14.8]
  lab-3:
    prior: [41.0, 21.3]
    world: [41.0, 21.3]
  kitchen:
    prior: [11.0, 13.0]
    world: [11.0, 13.0]
  conference:
    prior: [33.0, 13.0]
    world: [33.0, 13.0]
  restroom-women:
    prior: [15.8, 10.5]
    world: [15.8, 10.5]
  restroom-men:
    prior: [19.7, 10.5]
    world: [19.7, 10.5]
  print-room:
    prior: [23.95, 10.5]
    world: [23.95, 10.5]
  office-110:
    prior: [28.05, 10.5]
    world: [28.05, 10.5]
  server-room:
    prior: [16.15, 15.5]
    world: [16.15, 15.5]
  storage-2:
    prior: [20.2, 15.5]
    world: [20.2, 15.5]
  meeting-f:
    prior: [23.1, 16.6]
    world: [23.1, 16.6]
  meeting-g:
    prior: [28.45, 16.6]
    world: [28.45, 16.6]
start: {place: lobby, theta: 0.0}
tasks: [lab-3, lab-1, office-109]
method: metric
robot:
  radius: 0.25
  max_speed: 0.6
  lidar: {beams: 360, fov_deg: 270, max_range: 10.0}
trials: 2
limits: {time_per_task_s: 300}
success_radius: 0.5
