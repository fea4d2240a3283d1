"""A candidate's grade: its map, schedule, roots, twin run and constraints; certification."""

from design.grading.grader import candidate_key, choose_best, grade
from design.grading.results import DesignResult, DesignStatus, Grade, GradeStatus

__all__ = [
    "grade",
    "candidate_key",
    "choose_best",
    "Grade",
    "GradeStatus",
    "DesignResult",
    "DesignStatus",
]
