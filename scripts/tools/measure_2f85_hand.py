"""Print the Robotiq 2F-85 hand geometry measured from the Menagerie model (the method:
assets/kinova_gen3/hand_measurement.py); the constants of grasping/hand.py come from it.

Run: MENAGERIE_ROOT=../shared/menagerie python scripts/tools/measure_2f85_hand.py
"""

from __future__ import annotations

from assets.kinova_gen3.hand_measurement import measure


def main() -> None:
    for key, value in measure().items():
        print(f"{key:16s} {value:.4f}")


if __name__ == "__main__":
    main()
