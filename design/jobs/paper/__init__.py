"""The main job: the seed paper's cart-pendulum analysed, designed and reproduced end to end."""

from design.jobs.paper.job import run_paper

__all__ = ["run_paper"]
