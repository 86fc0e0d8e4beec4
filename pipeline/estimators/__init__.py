"""State estimators: conventional MEMS (paper §2), the paper's hybrid, and our filters."""
