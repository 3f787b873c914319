name: typo
scenarios: 24
scenario:
  planner:
    n_smaples: 8
