from sutton.cli import main

raise SystemExit(main())
