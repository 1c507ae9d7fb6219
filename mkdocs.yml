site_name: lime_sim
site_description: A Python sandbox for intent-conditioned camera motion (LIME)
docs_dir: docs
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Policy and model: policy.md
  - Data engine and training: training.md
  - Benchmark: benchmark.md
  - Scanning: scanning.md
  - Navigation and teams: navigation.md
  - Missions: mission.md
  - Backends and robots: backends.md
  - Runs and scale-out: runs.md
  - Serving and viewing: serving.md
  - Errors and limits: errors.md
  - Conventions: conventions.md
  - Adding a plug-in: plugins.md
  - Results:
      - results/index.md
      - Look around, then leave the room (v12, the benchmark's strategy): results/leave-the-room-v12.md
      - Benchmark v12, leave the room: results/lime-bench-v2-full-v12-leave-the-room.md
      - Error budget on val (leave the room, look-around): results/error-budget-val-v12-leave-the-room.md
      - Look around before searching (v12): results/look-around-v12.md
      - Benchmark v12, look-around: results/lime-bench-v2-full-v12-look-around.md
      - Error budget on val (look-around, mean): results/error-budget-val-v12-look-around.md
      - One LIME (v12), chosen on val: results/one-lime-v12.md
      - Round 9 candidates (val, not shipped): results/round9-candidates.md
      - Rounds 10 and 11 candidates (val, not shipped): results/round10-candidates.md
      - Benchmark v12: results/lime-bench-v2-full-v12.md
      - Error budget on val (v12, v11): results/error-budget-val-v12.md
      - One LIME (v11), chosen on val: results/one-lime-v11.md
      - Benchmark v11: results/lime-bench-v2-full-v11.md
      - Error budget on val (v11, v7): results/error-budget-val.md
      - Benchmark v7: results/lime-bench-v2-full-v7.md
      - Benchmark v7 w/o gain: results/lime-bench-v2-full-v7-nogain.md
      - Quick ablations v7: results/lime-bench-v2-quick-ablations-v7.md
      - Benchmark baselines: results/lime-bench-v2-full-baselines.md
      - Benchmark visible_oracle and random: results/lime-bench-v2-full-vo-random.md
      - Scanning study v12: results/scan-study-v12.md
      - Scanning study v11: results/scan-study-v11.md
      - Scanning study, rooms (v12): results/scan-study-rooms-v12.md
      - Scanning study, rooms (v11): results/scan-study-rooms-v11.md
      - Scanning study v7: results/scan-study-v7.md
      - Team scan v7: results/team-lime-v7.md
      - Navigation v12, overshoot guard: results/navigation-v12-overshoot-guard.md
      - Navigation v12, arrival framing: results/navigation-v12-framing.md
      - Navigation v12, own stop: results/navigation-v12-own-stop.md
      - Navigation v12, stop rule and search: results/navigation-v12-stop-and-search.md
      - Navigation v11, own stop: results/navigation-v11-own-stop.md
      - Navigation v11: results/navigation-v11.md
      - Archive:
          - results/archive/index.md
          - Benchmark v3: results/archive/lime-bench-v2-full-v3.md
          - Benchmark v4: results/archive/lime-bench-v2-full-v4.md
          - Benchmark v5: results/archive/lime-bench-v2-full-v5.md
          - Benchmark v5 w/o gain: results/archive/lime-bench-v2-full-v5-nogain.md
          - Benchmark v6: results/archive/lime-bench-v2-full-v6.md
          - Benchmark v8: results/archive/lime-bench-v2-full-v8.md
          - Quick ablations v3: results/archive/lime-bench-v2-quick-ablations-v3.md
          - Quick ablations v4: results/archive/lime-bench-v2-quick-ablations-v4.md
          - Quick ablations v5: results/archive/lime-bench-v2-quick-ablations-v5.md
          - Quick ablations v6: results/archive/lime-bench-v2-quick-ablations-v6.md
          - Probe v3: results/archive/probe-v3.md
          - Probe v4: results/archive/probe-v4.md
          - Navigation, issue 14: results/archive/navigation-issue14.md
          - Navigation v4: results/archive/navigation-v4.md
          - Navigation v5: results/archive/navigation-v5.md
          - Navigation v6: results/archive/navigation-v6.md
          - Navigation v7: results/archive/navigation-v7.md
          - Navigation v8: results/archive/navigation-v8.md
          - Navigation v9: results/archive/navigation-v9.md
          - Navigation v10: results/archive/navigation-v10.md
          - Scan comparison, issue 15: results/archive/scan-compare-issue15.md
          - Team scan v6: results/archive/team-lime-v6.md
