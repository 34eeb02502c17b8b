from spidercal.cli import main

raise SystemExit(main())
