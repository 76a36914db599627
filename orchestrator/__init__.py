"""Quarter-bike suspension tuning: drive the QuarterBike FMU and optimize its design."""
