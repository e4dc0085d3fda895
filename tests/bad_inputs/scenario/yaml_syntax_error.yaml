name: [vehicles
game: vehicles
