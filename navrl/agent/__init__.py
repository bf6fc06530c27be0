"""The learner: a hand-written MLP, Eq. 4 Q-learning, policies. Arrays in, arrays out."""
