"""search layer: the extended Monte-Carlo tree search that binds skeletons (DESIGN section 5).

Entry point `search`; constants in `SearchConfig`; the UCB rule in `ucb.py`; the contract
with the world in `interfaces.py`.
"""
from treetamp.search.config import SearchConfig
from treetamp.search.export import tree_to_dict
from treetamp.search.interfaces import Decision, Failure, Outcome, Policy, StepRunner
from treetamp.search.mcts import SearchResult, search
from treetamp.search.nodes import Node
from treetamp.search.plan import PlanStep
from treetamp.search.policies import RandomPolicy
from treetamp.search.reward import reward
from treetamp.search.ucb import select_ucb, ucb_score

__all__ = [
    "Decision", "Failure", "Node", "Outcome", "PlanStep", "Policy", "RandomPolicy",
    "SearchConfig", "SearchResult", "StepRunner", "reward", "search", "select_ucb",
    "tree_to_dict", "ucb_score",
]
