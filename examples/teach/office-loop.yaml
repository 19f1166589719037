name: teach-office-loop
description: >
  Visual path control on a route taught at night: the simulated teacher drives
  lobby -> storage-1 -> meeting-b -> corridor-southwest when the scenario loads;
  the place-graph method then goes back to the lobby by the taught images alone.
world: {map: ../../src/toponav/sim/worlds/data/office-loop/world.yaml}
prior: {kind: teach, route: [lobby, storage-1, meeting-b, corridor-southwest], lighting: nominal, seed: 0}
places:
  lobby: {world: [23.5, 3.0]}
  storage-1: {world: [17.8, 3.0]}
  meeting-b: {world: [13.45, 4.6]}
  corridor-southwest: {world: [7.0, 7.0]}
start: {place: corridor-southwest, theta: 0.0}
tasks: [lobby]
method: place-graph
robot:
  radius: 0.25
  camera: {width: 512, height: 128, every: 2}
trials: 2
limits: {time_per_task_s: 400}
success_radius: 0.5
