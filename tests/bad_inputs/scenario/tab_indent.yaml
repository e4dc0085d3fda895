name: vehicles
	game: vehicles
