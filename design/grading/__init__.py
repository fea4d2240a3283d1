"""A candidate's grade: its map, operating point, roots, twin run and constraints;
certification and verification."""

from design.grading.grader import GRADES, candidate_key, choose_best, grade, grade_all
from design.grading.results import (
    Candidate,
    CandidateStatus,
    DesignResult,
    DesignStatus,
    StatusGroup,
)

__all__ = [
    "grade",
    "grade_all",
    "GRADES",
    "candidate_key",
    "choose_best",
    "Candidate",
    "CandidateStatus",
    "StatusGroup",
    "DesignResult",
    "DesignStatus",
]
