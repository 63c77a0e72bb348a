"""Results: metrics files, the paper's figures, videos, the report, the benchmark, goldens."""
