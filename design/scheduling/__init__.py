"""Stable regions of the delay space (one, two or more delays) and delay scheduling."""

from design.scheduling.regions import map_regions, regions_of
from design.scheduling.schedule import Schedule, schedule_delays

__all__ = ["Schedule", "schedule_delays", "map_regions", "regions_of"]
