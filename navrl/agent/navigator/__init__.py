"""The navigator, navrl's own learner: observation, measured motion, sub-goals, shield, policy
and the n-step double DQN behind them (docs/paper.md, "The navigator")."""
