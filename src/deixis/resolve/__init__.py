"""Target resolution (paper Sec. 5): candidates, distances, decisions, probabilities, questions."""

from deixis.resolve.candidates import Candidates
from deixis.resolve.decide import (
    CandidateScore,
    Resolution,
    ResolverConfig,
    decide,
    decide_batch,
    probabilities,
    resolve,
)
from deixis.resolve.question import clarification_question

__all__ = [
    "CandidateScore",
    "Candidates",
    "Resolution",
    "ResolverConfig",
    "clarification_question",
    "decide",
    "decide_batch",
    "probabilities",
    "resolve",
]
