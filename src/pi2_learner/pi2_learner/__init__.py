"""The PI² family of learners (numpy only, ask/tell) and the nodes that run them over ROS 2."""

from dmp_executor.quiet_start import quiet_until_running

quiet_until_running()  # first: a stop while a node process imports prints one line, no traceback

from .cma_es import CmaEs
from .learner import Learner
from .pi2 import Pi2
from .pi2_cma import Pi2Cma
from .pibb import PiBb
from .pibb_cma import PiBbCma
from .variants import VARIANTS, make_learner

__all__ = ["CmaEs", "Learner", "Pi2", "Pi2Cma", "PiBb", "PiBbCma", "VARIANTS", "make_learner"]
