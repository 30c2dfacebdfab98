site_name: uuvsynth
site_description: Design and certify DESO-based leader-following consensus controllers for fleets of UUVs
docs_dir: docs
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - tables
  - toc: {permalink: true}
  - pymdownx.snippets: {base_path: ["."], check_paths: true}   # index.md includes README.md's sections
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
validation:
  links: {not_found: warn, anchors: warn, absolute_links: warn, unrecognized_links: warn}
nav:
  - Home: index.md
  - Configuration reference: configuration.md
  - Method and certificate: method.md
  - Certifying for the network: network.md
  - Designing for the network: designing-for-the-network.md
  - Any switching order: any-order.md
  - Verification and the water: verification.md
  - Exact propagation: exact-propagation.md
  - Deployed gains: deployed-gains.md
  - Large fleets: large-fleets.md
  - Sweeps and tuning: sweeps.md
  - Architecture: architecture.md
  - Decisions: decisions.md
  - Development: development.md
  - Performance: performance.md
