"""Edge code that reads files: car files (TOML with unit strings) and aeromap grids."""

from aeroride.io.carfile import car_from_dict, example_car_path, load_car, loads_car
from aeroride.io.units import CarFileError

__all__ = ["CarFileError", "car_from_dict", "example_car_path", "load_car", "loads_car"]
