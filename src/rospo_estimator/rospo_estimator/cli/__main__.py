"""python -m rospo_estimator.cli: the scripts/rospo command."""
from rospo_estimator.cli.main import main

main()
