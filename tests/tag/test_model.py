"""CRF marginals by forward-backward agree with brute-force enumeration; the learning-rate schedule."""

from __future__ import annotations

import itertools

import torch
from torchcrf import CRF

from stages.tag.model import crf_marginals


def _brute(crf: CRF, em: torch.Tensor, n: int) -> torch.Tensor:
    L = em.size(-1)
    scores = {}
    for path in itertools.product(range(L), repeat=n):
        s = crf.start_transitions[path[0]] + em[0, path[0]] + crf.end_transitions[path[-1]]
        for t in range(1, n):
            s = s + crf.transitions[path[t - 1], path[t]] + em[t, path[t]]
        scores[path] = s
    z = torch.logsumexp(torch.stack(list(scores.values())), 0)
    marg = torch.zeros(n, L)
    for path, s in scores.items():
        for t, k in enumerate(path):
            marg[t, k] += torch.exp(s - z)
    return marg


def test_marginals_match_enumeration_with_padding():
    torch.manual_seed(0)
    L = 3
    crf = CRF(L, batch_first=True)
    with torch.no_grad():
        for p in crf.parameters():
            p.normal_()
    em = torch.randn(2, 4, L)
    mask = torch.tensor([[1, 1, 1, 1], [1, 1, 0, 0]], dtype=torch.bool)
    with torch.no_grad():
        marg = crf_marginals(crf, em, mask)
    assert torch.allclose(marg[0], _brute(crf, em[0], 4), atol=1e-5)
    assert torch.allclose(marg[1, :2], _brute(crf, em[1, :2], 2), atol=1e-5)
    assert torch.allclose(marg[0].sum(-1), torch.ones(4), atol=1e-5)
