from studio.cli.app import main

raise SystemExit(main())
