name: teach-floor
description: >
  Visual path control on a route taught at night: when the scenario loads, the
  simulated teacher drives hall-9 -> hall-3 -> office-1 -> hall-3 -> office-2 and
  types the names; the place-graph method then goes from office-1 to office-2
  and back to hall-9 by the taught images alone (no map). The world is the
  floor of `toponav bench teach` (docs/teach-repeat.md).
world: {map: teach-floor.yaml}
prior: {kind: teach, route: [hall-9, hall-3, office-1, hall-3, office-2], lighting: nominal, seed: 0}
places:
  hall-9: {world: [9.0, 6.5]}
  hall-3: {world: [3.0, 6.5]}
  office-1: {world: [3.0, 3.3]}
  office-2: {world: [3.0, 9.7]}
start: {place: office-1, theta: 0.0}
tasks: [office-2, hall-9]
method: place-graph
robot:
  radius: 0.25
  camera: {width: 512, height: 128, every: 2}
trials: 2
limits: {time_per_task_s: 300}
success_radius: 0.5
