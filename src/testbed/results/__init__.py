"""Results: metrics files, the paper's figures, videos, the report, the sweep and the goldens."""
