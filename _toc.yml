format: jb-book
root: index
parts:
  - caption: The model
    numbered: true
    chapters:
      - file: model
      - file: solo-flyer
  - caption: Separation-preserving flapping
    numbered: true
    chapters:
      - file: in-phase
      - file: out-of-phase
      - file: harmonics
      - file: leader-harmonics
  - caption: Stability and spacing
    numbered: true
    chapters:
      - file: stability
      - file: chains
      - file: equilibria
  - caption: Beyond the paper
    numbered: true
    chapters:
      - file: drag-law
      - file: unequal-flyers
      - file: passive-chains
      - file: rings
      - file: cost-and-margin
      - file: robustness
      - file: feedback
  - caption: Numerical methods
    numbered: true
    chapters:
      - file: formulations
  - caption: Checking the paper
    numbered: true
    chapters:
      - file: errata
      - file: reproduction
  - caption: Reference
    chapters:
      - file: api
      - file: references
      - file: execution
      - file: performance
