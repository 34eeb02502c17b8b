# Use spidercal from your robot's repository:
#
#   repos:
#     - repo: <this repository's URL>
#       rev: <a tag or commit>
#       hooks:
#         - id: spidercal-validate
#           files: ^profiles/.*\.ya?ml$      # where your profiles live
#           args: [--strict]                  # optional: warnings fail too
- id: spidercal-validate
  name: spidercal validate
  description: Check spidercal robot profiles (structure, servo travel, geometry, reach sectors, stance).
  entry: spidercal validate
  language: python
  files: (^|/)profiles/.*\.ya?ml$
  types: [yaml]
  pass_filenames: true
  require_serial: true
