"""The design searches and the validated design spec."""

from design.search.spec import DesignSpec, parse_design

__all__ = ["DesignSpec", "parse_design"]
