"""The studies of thesis chapter 6 as experiment definitions (plus ``smoke``), one module per
section: motion (§6.1.1-6.1.2), coverage (§6.1.3, §6.2), target reaching (§6.3), communication
range (§6.4), allocation (fairness §6.5.1-6.5.2, faults §6.5.3)."""
