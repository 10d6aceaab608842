from inferact.cli import main

raise SystemExit(main())
