name: office-open
seed: 0
frame: world
places:
  lobby: [4.0, 2.5]
  open-plan-west: [1.05, 13.0]
  open-plan-centre: [10.5, 13.0]
  open-plan-east: [20.0, 13.0]
  open-plan-south: [15.0, 6.0]
  open-plan-north: [15.0, 20.0]
  corridor-north: [18.0, 23.5]
  corridor-east-north-end: [37.0, 29.0]
  corridor-east-south-end: [37.0, 1.0]
  office-101: [2.2, 27.25]
  office-102: [6.4, 27.25]
  office-103: [10.55, 27.25]
  meeting-a: [14.5, 25.9]
  lab-1: [20.7, 27.25]
  office-104: [25.45, 27.25]
  meeting-b: [29.05, 25.9]
  office-105: [34.0, 27.25]
  office-106: [42.0, 2.05]
  lab-2: [42.0, 6.75]
  storage-1: [42.0, 11.7]
  office-107: [42.0, 16.75]
  storage-2: [42.0, 21.65]
  office-108: [42.0, 26.9]
  copy-room: [10.35, 2.5]
  restroom-men: [15.0, 2.5]
  storage-3: [19.65, 2.5]
  restroom-women: [24.35, 2.5]
  kitchen: [29.0, 2.5]
  office-109: [33.65, 2.5]
  breakout: [32.3, 13.0]
rooms: {office-101: office, office-102: office, office-103: office, meeting-a: meeting, lab-1: lab, office-104: office,
  meeting-b: meeting, office-105: office, office-106: office, lab-2: lab, storage-1: storage, office-107: office,
  storage-2: storage, office-108: office, lobby: lobby, copy-room: print, restroom-men: restroom, storage-3: storage,
  restroom-women: restroom, kitchen: kitchen, office-109: office, breakout: breakout}
