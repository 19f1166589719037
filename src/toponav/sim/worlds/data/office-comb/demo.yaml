name: office-comb-demo
description: '48 x 28 m office: main corridor with four dead-end wings of rooms'
world: {map: world.yaml}
prior: {kind: grid, map: world.yaml}
places:
  lobby:
    prior: [23.0, 2.5]
    world: [23.0, 2.5]
  corridor-west-end:
    prior: [1.0, 6.2]
    world: [1.0, 6.2]
  corridor-east-end:
    prior: [47.0, 6.2]
    world: [47.0, 6.2]
  wing-a-entrance:
    prior: [6.0, 6.2]
    world: [6.0, 6.2]
  wing-a-end:
    prior: [6.0, 27.0]
    world: [6.0, 27.0]
  wing-b-entrance:
    prior: [18.0, 6.2]
    world: [18.0, 6.2]
  wing-b-end:
    prior: [18.0, 27.0]
    world: [18.0, 27.0]
  wing-c-entrance:
    prior: [30.0, 6.2]
    world: [30.0, 6.2]
  wing-c-end:
    prior: [30.0, 27.0]
    world: [30.0, 27.0]
  wing-d-entrance:
    prior: [42.0, 6.2]
    world: [42.0, 6.2]
  wing-d-end:
    prior: [42.0, 27.0]
    world: [42.0, 27.0]
  lab-1:
    prior: [9.45, 9.45]
    world: [9.45, 9.45]
  office-101:
    prior: [9.45, 13.55]
    world: [9.45, 13.55]
  office-102:
    prior: [9.45, 17.7]
    world: [9.45, 17.7]
  storage-1:
    prior: [9.45, 21.85]
    world: [9.45, 21.85]
  office-103:
    prior: [9.45, 25.95]
    world: [9.45, 25.95]
  office-104:
    prior: [14.55, 9.45]
    world: [14.55, 9.45]
  office-105:
    prior: [14.55, 13.55]
    world: [14.55, 13.55]
  office-106:
    prior: [14.55, 17.7]
    world: [14.55, 17.7]
  office-107:
    prior: [14.55, 21.85]
    world: [14.55, 21.85]
  office-108:
    prior: [14.55, 25.95]
    world: [14.55, 25.95]
  office-109:
    prior: [21.45, 9.55]
    world: [21.45, 9.55]
  office-110:
    prior: [21.45, 14.4]
    world: [21.45, 14.4]
  office-111:
    prior: [21.45, 19.85]
    world: [21.45, 19.85]
  office-112:
    prior: [21.45, 25.3]
    world: [21.45, 25.3]
  office-113:
    prior: [26.55, 9.55]
    world: [26.55, 9.55]
  office-114:
    prior: [26.55, 14.15]
    world: [26.55, 14.15]
  office-115:
    prior: [26.55, 19.5]
    world: [26.55, 19.5]
  meeting-a:
    prior: [27.7, 26.45]
    world: [27.7, 26.45]
  lab-2:
    prior: [36.0, 10.1]
    world: [36.0, 10.1]
  office-116:
    prior: [33.45, 14.9]
    world: [33.45, 14.9]
  lab-3:
    prior: [33.45, 19.35]
    world: [33.45, 19.35]
  lab-4:
    prior: [33.45, 24.85]
    world: [33.45, 24.85]
  meeting-b:
    prior: [39.7, 14.25]
    world: [39.7, 14.25]
  meeting-c:
    prior: [39.7, 20.35]
    world: [39.7, 20.35]
  office-117:
    prior: [38.55, 25.45]
    world: [38.55, 25.45]
  office-118:
    prior: [2.55, 9.95]
    world: [2.55, 9.95]
  meeting-d:
    prior: [3.7, 14.3]
    world: [3.7, 14.3]
  meeting-e:
    prior: [3.7, 18.65]
    world: [3.7, 18.65]
  office-119:
    prior: [2.55, 25.0]
    world: [2.55, 25.0]
  office-120:
    prior: [45.45, 10.2]
    world: [45.45, 10.2]
  office-121:
    prior: [45.45, 15.3]
    world: [45.45, 15.3]
  office-122:
    prior: [45.45, 20.5]
    world: [45.45, 20.5]
  meeting-f:
    prior: [44.3, 26.65]
    world: [44.3, 26.65]
  kitchen:
    prior: [2.1, 2.5]
    world: [2.1, 2.5]
  print-room:
    prior: [6.45, 2.5]
    world: [6.45, 2.5]
  office-123:
    prior: [11.35, 2.5]
    world: [11.35, 2.5]
  office-124:
    prior: [16.5, 2.5]
    world: [16.5, 2.5]
  restroom-women:
    prior: [29.15, 2.5]
    world: [29.15, 2.5]
  restroom-men:
    prior: [33.35, 2.5]
    world: [33.35, 2.5]
  storage-2:
    prior: [37.7, 2.5]
    world: [37.7, 2.5]
  office-125:
    prior: [42.05, 2.5]
    world: [42.05, 2.5]
  office-126:
    prior: [46.05, 2.5]
    world: [46.05, 2.5]
start: {place: lobby, theta: 0.0}
tasks: [meeting-f, kitchen, office-122]
method: metric
robot:
  radius: 0.25
  max_speed: 0.6
  lidar: {beams: 360, fov_deg: 270, max_range: 10.0}
trials: 2
limits: {time_per_task_s: 300}
success_radius: 0.5
