"""Searching G's support for failures and estimating how rare they are (beyond the paper).

``clearance falsify`` looks for operating conditions under which the controller violates the
spec, guided by the continuous safety margin; ``clearance estimate`` estimates P_G(fail) by
importance sampling from an adapted proposal; ``clearance sensitivity`` measures which
parameters drive failures (Sobol' indices). Their rollouts go to the ledger as *search
campaigns*: recorded, chained and auditable, never approval evidence (they were not drawn
from G).
"""

#: ``clearance falsify --method``, the default first: on BC-EXPERT2-PPO-250k under ``paper``,
#: where plain sampling finds 0.6 % failing rollouts, Thompson sampling found 39–73 % in 1,000
#: (bench/falsify.py); single noisy margins misguide CMA-ES and the cross-entropy method longer.
FALSIFY_METHODS = ("thompson", "cma", "cem", "sobol", "random")
#: ``clearance estimate --method``: importance sampling with a cross-entropy proposal over ζ (is-ce) or over
#: the per-step nuisance (sis-ce, sequential), or plain sampling.
ESTIMATE_METHODS = ("is-ce", "sis-ce", "mc")
