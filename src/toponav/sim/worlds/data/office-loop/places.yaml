name: office-loop
seed: 0
frame: world
places:
  lobby: [23.5, 3.0]
  corridor-southwest: [7.0, 7.0]
  corridor-southeast: [37.0, 7.0]
  corridor-northeast: [37.0, 19.0]
  corridor-northwest: [7.0, 19.0]
  meeting-a: [8.9, 4.6]
  meeting-b: [13.45, 4.6]
  storage-1: [17.8, 3.0]
  office-101: [29.95, 3.0]
  office-102: [35.45, 3.0]
  office-103: [9.2, 23.0]
  office-104: [15.6, 23.0]
  meeting-c: [24.2, 21.4]
  meeting-d: [29.85, 21.4]
  office-105: [34.8, 23.0]
  lab-1: [3.0, 4.6]
  office-106: [3.0, 10.85]
  office-107: [3.0, 14.6]
  meeting-e: [4.6, 19.05]
  office-108: [41.0, 4.6]
  lab-2: [41.0, 11.1]
  office-109: [41.0, 14.8]
  lab-3: [41.0, 21.3]
  kitchen: [11.0, 13.0]
  conference: [33.0, 13.0]
  restroom-women: [15.8, 10.5]
  restroom-men: [19.7, 10.5]
  print-room: [23.95, 10.5]
  office-110: [28.05, 10.5]
  server-room: [16.15, 15.5]
  storage-2: [20.2, 15.5]
  meeting-f: [23.1, 16.6]
  meeting-g: [28.45, 16.6]
rooms: {lobby: lobby, meeting-a: meeting, meeting-b: meeting, storage-1: storage, office-101: office,
  office-102: office, office-103: office, office-104: office, meeting-c: meeting, meeting-d: meeting,
  office-105: office, lab-1: lab, office-106: office, office-107: office, meeting-e: meeting, office-108: office,
  lab-2: lab, office-109: office, lab-3: lab, kitchen: kitchen, conference: conference, restroom-women: restroom,
  restroom-men: restroom, print-room: print, office-110: office, server-room: server, storage-2: storage,
  meeting-f: meeting, meeting-g: meeting}
