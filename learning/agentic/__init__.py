"""Learning the agentic layer (paper §4.1–4.3): samples for the verifier, scheduler and planner from traces,
chat-format export, the learned verifier and scheduler, and GRPO for the scheduler.

- :mod:`learning.agentic.samples` — per-component samples rebuilt from traces (what each component received);
- :mod:`learning.agentic.chat` — ``esk dataset export format=chat`` (system/user/assistant JSONL, images as files);
- :mod:`learning.agentic.encode` — numbers from a verifier request and from Ψ (numpy only; train = deploy);
- :mod:`learning.agentic.nets` — the small torch models;
- :mod:`learning.agentic.train` — ``esk train learner=verifier|scheduler`` (and ``algo=grpo``);
- :mod:`learning.agentic.deploy` — ``verifier=learned`` and ``scheduler=learned``;
- :mod:`learning.agentic.grpo` — group-relative policy optimisation on closed-loop returns.
"""
