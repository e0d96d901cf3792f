"""refiner stages."""
