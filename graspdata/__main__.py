from graspdata.cli import main

raise SystemExit(main())
