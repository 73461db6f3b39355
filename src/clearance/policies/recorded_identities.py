"""The source digests built-ins were recorded under before they declared their identities
(``policies/builtin_identity.py``), each beside the declared identity of the same controller —
the same law, gains and arguments, whose rows re-simulate bit for bit (``tests/fixtures/ledgers/
before_declared_identities.sqlite``, recorded by the code of that time, audits clean).

Written once, from the code as it stood when identities became declared; never extended: a law
whose ``LAW_VERSION`` is raised has a new identity, which maps to nothing here."""

from __future__ import annotations

import functools
from typing import Any

from clearance.policies.base import sha256_text

_PAIRS = (
    ("1e904cb8b17bbe9bbf90248228c0155bd7441b5657554bc3604fb2d019b360e5", "0d4f83f50cc7d0c46d098619c5b5fb0d778c5e747bf317766e8db1e2565340bb"),  # lunar-lander heuristic
    ("f2eb40533bdca5fb79e6358fdea070e74e72aa9b8aad7c65e032760c21420d71", "fca1bf1531e35a36f5e0edae62a158187f3dd49c5f2a5c0807f69020c5e35cb5"),  # lunar-lander tuned-heuristic
    ("00b1bb8903ba611de6973665b1e2667fbbe410b6de994404573c6e0f63c710e5", "9d4213528a450f55077da0d3c8f59ad7329d6dac29e5feb9e7d85175b7854d62"),  # lunar-lander expert-heuristic
    ("3bab3eaf176484d76a1d093759482be11b206ef99a592a89e7d4dfb37f82193b", "418c3f63cc18fcf48a71cb07c3a598de11894038c433f34eadec77d58a5c5c0e"),  # lunar-lander expert-heuristic-2
    ("5be22494e2ef2fce47b941f8924e9e6f8ae50330a42ef29d7693ed09a6717e77", "a4adbc26a20e120d18534d2f89fffec80f0bbd3a9a25363b366ea61f01b277ef"),  # lunar-lander random
    ("38162a501dc44337a3f81da7bed227c5844a6e247bd6b9d6159604927fda73b3", "355076eab2129cfb5715b8ee86c1bf752f33a7ab7ffe73a47f2a3cc3c3e26085"),  # lunar-lander-discrete heuristic
    ("bd22bc7ca7339805947bb6142682cde1875651e5491a7d088951da4204994218", "b6b24bc5d129126ea12e4cc0c9b5755a92dc035624809592bd0831ca839744ab"),  # lunar-lander-discrete tuned-heuristic
    ("9a5a85490832a1feabfdefb0b40a2e21b763ac89d6eca72b81bd96e30f42406e", "178a2b507270553e20b7519b01534990dbaf0aaa907d12cd72d0a610218d7c09"),  # lunar-lander-discrete expert-heuristic
    ("eccb611a19dc5e0d148534b44bcd7f896e6c5ac798304c9c548e6b0d8db35f5e", "c0c57f3d493fad18d5d5223213efb313edea1ff8cf76f7b6bd7f4340a2bce0c0"),  # lunar-lander-discrete expert-heuristic-2
    ("35040fbe5434ae65e9c27f7ff4a876dd7cd0aca1fa93be5f79fb6048b90fb184", "d0f4e34ec071864045e89a41e6289d935e5800da14b510d4d8c0a8de4e4fe7f2"),  # lunar-lander-discrete random
    ("e5fca7ba17afb9299dc6ef0a51154b045d195cf7f8b45536fb3484459f306c9f", "873b20f9598be692067487e4bf641395985bb62d434e243604f48c0b0c56bda2"),  # cart-pole pd
    ("a94351fdc42a4eca1f1bd48c45959f2f4cd7d0a4fef37f0f626484f9d7a95035", "e2d784ec2efa8a2448137aa38befadb4779dcc77e3595b15b99305e1d22e1dfe"),  # cart-pole random
    ("933d1d85c4066859621a3b6a370ad1715218d9dcd8434753d62a512f632c7db5", "b441528fc6729709de2907ac7b56be61c445000862f7990d545f1cf1edbddc54"),  # calibration idle
    ("5c2c7769e7d712f93aaffcabb4774d018eec1a337148a81c6efad56b26572d69", "13a43d5c9cb61f1cdf3a5552aa57e6e40e15a59b419394f4a64611e21e7136b0"),  # calibration candidate-1
    ("ba093c5e3503ff5db8031313cd57135bba851d7d94e94e054f8f54f425817678", "463912031ddac60ab46c94f2daa018a3cef5f6a3fa64069d53482b457f95da6d"),  # calibration candidate-2
    ("e79d6db0fd5bee6bbc91f1e0aab0a43865fdc836a2e5a5c216ad40ea5c6cf413", "27ea317de39662f10acdd5603e5b1f0b376818fcb8501211a0488961557d110c"),  # calibration candidate-3
    ("07c20632c506e95c44a71c2791cb1f8abf4dc1d37aa25f158160244b57747f0d", "1de73f5730d512375565cba48ab35a47d87a0bf354d57a9a2203b6bae3595225"),  # calibration candidate-4
    ("617ede937a81ad7f436565846f5b3eaa52da6356fe2f99bada65e186a04763f7", "ee9b10133f9e34c2df5370aac215e829ca455a60e9f3bb4ce615df6a5927d4b5"),  # calibration candidate-5
    ("c22cca32ed198f41a20726c2ba77cd9c977701fdcd8f904ed5cfebaab8689dc8", "2087ae01c7087104dfa0d6dca3cc450ebc12d97c008935539875b710db6b74e5"),  # calibration candidate-6
    ("58745ea631f8f0ff91e120cfe4127f2f494233e69d21e7b3fe179e1a8ff367a4", "b038a5ea4f6a04fa6600d79984dcb1c9b6d37a59e6e0bfb2bad5501fee42f158"),  # calibration candidate-7
    ("7594764ae0ccd5dab72cebfb195f66aeb5c87039f2d598bf5bbb33c52febcede", "c301e2b21e23e1e65ee0663a97ba8abf931132331f157591d5983e4aec286d02"),  # calibration candidate-8
    ("0b77f1a785667a3c7c5baa90bebaa3ba82f10c18482fc1376363c3ec8dca321b", "c07f829be163609a6a999d8ffd6cd12e7527edb548aa95ac3ad0aa9e3fff3ffe"),  # calibration candidate-9
    ("31e0ccb0828a205c98caf9bf0b056cf1f583b6f710201bf8141e2f8a9f50ace6", "a6b48f2041da2fc5d5334b0e86444a1cea82d3701e956a0e6aa9757ac3fdcf2f"),  # calibration candidate-10
    ("ae1dd8d5d5fc848fc8900868c0a80faecc24f775c39f0af061b2b6d938ddcdaa", "8181ee5c5760907512af8cb8c4337febf03bdf17d11ddb408c30180f71a32ec5"),  # calibration candidate-11
    ("f2270de01ef3768e0bdaf6ec58378dabf1c6d4d6b7391f8d3e76b14121692a1a", "c2d578f431c717ee793cde94786a2bd9ee44c5da6681dcedab9a8390ca27c2a4"),  # calibration candidate-12
    ("1cef8392985d779070b76169907e315c90bf3394e17a0073de4419291c390e09", "9c6a82103c2050314e0bf26b3ca8a046fe6bc4f5f01171aeac8af77c17a63396"),  # calibration candidate-13
    ("0266f809d0923e9ae3c1e347cb4e0a1fa51c1d16bc373456ac4c1e58be42bf2a", "133e72fd4a9788ddfffa8b436c89e29efdf9641a84858f4985ed3e5cbe9c5518"),  # calibration candidate-14
    ("14b433caeb31e6eaf7cbdbc79be6e5ef7922c0728d5912d06b2df0d796bb31d0", "10b4b1f5d9dbfe55ad0cdd891641d9c9ba46b8fe02c6b77eefd52ad268edee23"),  # calibration candidate-15
    ("927e346eeac155a1e5174db9e3458e14bfd603327fae97833b665ddfe6d697e4", "662cb9a757d8828b7b94559baf4f4453e0f179f5f8204ca986779f318352d58f"),  # calibration candidate-16
    ("c6df81ab2824b5234f4a57ca126f60a947a7fffeed6bcf20c8b9b51b2e682385", "9b9a87b0d3344dc93362c5d9e0809c9cc5d9cdf07dd7bc9c729d55f0998fa4ca"),  # calibration candidate-17
    ("1ce4a62b02eb11cfa121acaf0c9c8e0fda7c590154809e6ed45769249d03e3d2", "b2895ac7cb7371413b2574ec669940ec7094aa79b247b950c75213b757408a6b"),  # calibration candidate-18
    ("dfadc997272ce96a2ffa0e86b1f5d03e805b4cc75394589cfd1567cf0e6f254f", "51c46253b74a76af6c87280745bcc75abb3145568fd0eb6449134958764e377a"),  # calibration candidate-19
    ("72c29efcb1efad9ab4bcaa88f75e74d13363f44767291a2f906d799f56ad845e", "3076326a5ac6502918a0be00fe8c61f52911c092e40ce0a3ed0c30eb500b0ddb"),  # calibration candidate-20
    ("e7912eb91a0b0c1648cd6363b9bdec228cabcedc4d8e500070ce0228fe3a4797", "c8f632ae10f7033dda7800cdd3b901883a313042aa09fe2790243618212a3e61"),  # calibration candidate-21
    ("12eeb8756ce55cfe7c84e63905bbcf04e450a77afc9d5fe85072b7c443708489", "7d84f6b010b045c3f75f1a5df47245cc01b3e13f7623142c9ac0adcdfd80ac6c"),  # calibration candidate-22
    ("d1ff88acde50dd76c9760a07d7c2eebb48e6d04ce21d29b9f97beb8be64f1af8", "df135f74d5db3c41f15c7b394025f1dcfa25e067902e6c2b81a0f51f112643a6"),  # calibration candidate-23
    ("5959b38ce6d063151a3f0a5815fa11da51ce81d7b5e52fcab810d06054a6d1f2", "042eddb4661e7e86b3c3878c102505b06426f40eb373f0c0a8f0ecf509f954e9"),  # calibration candidate-24
    ("dce2a10b1453b59d5e34bfd888fe31d66a7c6664801069fe355262ab9d53cb50", "0d3e969b8cc4bf08bdf4823fbd993bc5f720731e1af675606c6cf3987d2e00c4"),  # calibration candidate-25
    ("42bec442e0bdfd42553aaa99a6f037d12223fe36a59fdf4a631982b00439baf5", "f8063bff7ae02a50e7896713dd02c4ec44b531bd3763d02473f037f2e4cf84db"),  # calibration candidate-26
    ("9333ab269951008343429ac219c7b0c186aa53c2d53b0c538ec26bff63a089af", "e967167309f06ee66b08a99116691749711e1eb49e31fd6d35a27c327397b672"),  # calibration candidate-27
    ("79a65b84277085a2e869d661f60b465e7376d4a34c75be1a289b28071e269d6f", "c13ba97f0a506c49b240e9ccec6086a293ceee9af6d17f05fe5a4ae995494abf"),  # calibration candidate-28
    ("d8b075c43a53ea032704c8c8ba18250dab5d554ae3839589847e64fd87e257a3", "ff85fba329b756c882d163efcd19838d6ca955f1827a1b0089650d81787be7ec"),  # calibration candidate-29
    ("43b35bc3fe226ca0ffc58783b1609127905b15a29c892a285d37a9f1e638d8f5", "cc4ba04fac4d18df1fabaeb34a647fa4c29598c88fdda5ae346af45c6e85be98"),  # calibration candidate-30
    ("be2375465133b5dddd1e3bd26b495d428342fa4a9864a242d2ba057b1819b5f7", "cc76a94f7895c1a8dab8f3d41b8729972c923994272ef9d0f3d9e796ac259147"),  # calibration candidate-31
    ("6115366337074eefa6abceb80d5dc238bc5a4314a06a03290d67daffe32ea4b6", "6a80f84e34b2bc4d6a6d705d92f9c592cdc72f76973bca8abb882227a86f4ed0"),  # calibration candidate-32
    ("33c0f72ca491e7730cc6e82c504d8897fc643ea4b3400970cf8d0237039271a6", "11b369d00dd648395fc10419e977c78632ac7ed9a3d764e06cf8b405fb793b50"),  # calibration candidate-33
    ("54f3ca9517c5868406e9e4bedb6554de8950feb7650802da9f16ee856bfc06a1", "8363a4e29ecfcd563d29cfcb95a7b9acb67f5c87a6016bc2c9477c4ae79c9f79"),  # calibration candidate-34
    ("cc6a4bc4d4293b6e923f0ecff59d284d38a3bce12cd1f594f760ada4b0efc4bb", "4c06a12928da59b0893951279b0b6db7f3834b59cf51b9849c158ff4c3aa91b0"),  # calibration candidate-35
    ("fd98dccf6ffbe4d4a8933ca9facc25124284bd41ee50c5caa330f86333601640", "83789017b25fd46cc676214d9452860888d57091c7e284c8f6ce0ba62fb50229"),  # calibration candidate-36
    ("595d5bb888cd00c94ab1204209234e150c915fc9191c82e359bd713e7c0ec5d8", "c69c035724c03c754a9bd99d02691834f932426fb221ffad3fc1be6c0be48212"),  # calibration candidate-37
    ("c5f220e4577d5c7451652599a84a722eeade49d52c58c0c4ea78676f6d41f67c", "bf0cd3163f2e84deb173cc560010887d45f7cd4aa9ec95fabb1c27dfd73b9392"),  # calibration candidate-38
    ("d67b0a8f0e9eef02ce1d45312f67daf1f07bbca711c04d144e1e4290c907628d", "7b05e99f0d59252363b357b78f19a7db91b38197081e39b68e633c6381e3f261"),  # calibration candidate-39
    ("e076211b9973e77a172176f130c9fa1e73e82a35380fd8a078434eddafbc52ff", "7bf49ffe8c5189ee63761430f85e934e23220930ab9adcd7309f87825c3b8349"),  # calibration candidate-40
    ("ae406fc8be00afd72ce59349cf8ef4a06d6f24c0d983fd80b69aa2af6363af9b", "1b45a56d0eaf0f4bd31a1927d2f683ba9428e8a4ed774b2992af9e7418b6e82a"),  # calibration candidate-41
    ("5cba786816934f4d0a9920b969686a435f0f376d85827db04d02d8078af5f543", "9f051322271e1855eb3ea022343a8b3f64d453b353cadfd1e51eceef6fcd13fb"),  # calibration candidate-42
    ("9d90f86ac765c13cada0491dff7949471ca9dc94d8f9f675b2e433f82653ceec", "d50896a91433d741e6f4427f0a2e7ad640d4c12d0982e1599b8f659f4fad39c4"),  # calibration candidate-43
    ("500f21349afdb6543d1117f5e981608678242a22108056503ba9287dd5be9315", "8c9893676884c63210ec932cc59a2cc8cfb92d429286da79104152d2420a5a38"),  # calibration candidate-44
    ("15fa79e86e5c0dbabb8ca8bc1208808de82f9a54fb74b1ba700940c8227e3e4a", "e055b7e7eacb0ce053d2a1ca762f4b5d03a547f06776ccf7803e144ed3269fb0"),  # calibration candidate-45
    ("45db76233d4b22e6e6d43cc9c0e0f187116db88061f222c6424a20793ef6da5a", "550ec9dedfca549d5c70bc526fee4820db483de648e8c612c47926c35a0542c9"),  # calibration candidate-46
    ("ffad1772f1768e779e003d11826474982a26d2f915091fcd5a48e0296a3ba04f", "1317c0ddcae59738133f3411603954a55fd61dd4fadcd20aa25146df77b5a776"),  # calibration candidate-47
    ("390e3db5f8c763c0b83adf9f12f738f09f5bebe0035f8f9c51ed0188083b86b3", "abc9912258055bd1ac520df055b7978006873218577a454155d0d002887673f2"),  # calibration candidate-48
    ("dfa6e02a2e3aa2ad68ca9590c259d0259405944ed003cfd8d9416ee3250a438a", "393c7bf6590dc62478eddc77a6818e8a681df8f11393fb7a428f23b976325f1d"),  # calibration candidate-49
    ("004f220e91f1a4fbc1c05aca53a7fe4f209bb17107130abf6b3f86ec97b85795", "52c62ee844c910307f412142abd547af9afdf721eedb97838535c6e89bf47bc2"),  # calibration candidate-50
    ("24b670056e4013f094120f68c822d2b7553422d94fac9b3250d5ee112a50a798", "c389c56db612b41fb3e59959a115dd2c13fc1c9ff25bb36f8de42d7b60358f97"),  # calibration candidate-51
    ("dcdaacf4cc81137321ce1447105051088656122a4a8d7310196c0e88b4581926", "4b4f082438e318d857841fc69fcc734378ba5ef3eb80fb4c9b1a41bbb72c3092"),  # calibration candidate-52
    ("37b70e486c4842fa7f6dce3eec3ff8d9e539ae1f66ba0cc907ceb87ede7aa337", "81a004287f6c7deefa3c59608fb542f92ba0fd1517cdcb81223d0d16c6ea8039"),  # calibration candidate-53
    ("986ce372e3e0e92290579201bdf28f54c934dbe3a3b9b44cd0cc6ba39dd6d1ec", "9e77541720b681877e5a4f2dfdbc2955f1780570e51ba0e7d509dd8882f2017e"),  # calibration candidate-54
    ("6e0df04a6e3d9115f85015640591721e488882bc81b0dd430fd503e9191ea599", "b27e1676fc9946775ea11624c37095bc464f44a220e36815cfdccce922b15ce9"),  # calibration candidate-55
    ("cf13d4cab4183d7e8e0094b96b7dd9db2a509debe194b93fe308dc88c5fc8c5e", "3ee7621ac80021f34b2e2079588df79e7d69536f369fea228da3920bea232532"),  # calibration candidate-56
    ("7801c61dde4021f1c00ce104b7267d655f9c27a9bb8dc95ab9e4603004dfbbfb", "aa7869892c3175d78b571eb9a8116242b5f8075fd21a040e0e5ea3d2c7bea9ef"),  # calibration candidate-57
    ("dafd7fc409b9465dc9a59a6b80304cffa406423612f6134f1576e14577fccee6", "d60e140fdc20dcd1a9a65c9bb4f5fe812dfacddcb4ddbf3e4574cb5f1988a081"),  # calibration candidate-58
    ("030ae09933a08f50fef32ad8c5cf64d33587c4690d57b98fdda095c67d0f516e", "479e7d68c8a034435957955933a6f370f79548bf2a110e439d99dd68b6ca25e6"),  # calibration candidate-59
    ("37fee1b0da131e570d621f1eab604b51930acfbfb2398f3fc5304179176cc113", "29fb14636a9cd4b18d0bdc4f33d123470d7ac8a5beeca57698faad569f2ebdb8"),  # calibration candidate-60
    ("a9d5433b714a7a1c91efffd39029e8284bb7fed5c0798d4b7fe8a4934249ae67", "37d9dcb75eb0a829008ba4f3cfc23623cc026bd9e1996536dc6072864a52b527"),  # calibration candidate-61
    ("75c7c8161cc16c4e739ae2e2d6a98262799be9f015e65a86d0ab67c06d511d76", "02a2795bb98daa7cccb5a36bbf9a1eb0f04bbcd34a3d18dc8f98689e4f609937"),  # calibration candidate-62
    ("512faf1cffeb343b9bf8386d4f5659494067a61088cd634948ddee743603ee53", "ea7ab4980ef796e275b00c450edb36cfdb8813b724e13c20785c799a1b5dec71"),  # calibration candidate-63
    ("a426e0a0f603209b96c9846e54a76c87696e24aa84db47f4ade97af9d3c192f3", "e3b8bfb2332edcb0c1d4151fede34cc594f604f62a5043f472dbe15b99a61fd2"),  # calibration candidate-64
    ("f02010cf880949608b7bd75e0e09010d0eb46b730e51a5cf1496784ea22f4bb8", "ebdc0f06af295d94143043c0cf77783857ad18aa83d11355e4165c88aa6d4fe7"),  # calibration candidate-65
    ("52a7ced2945c79242cd61b822352b1c6b6e61418bb6038a06e010b5bf6a2f145", "d321d1c408b121b401c03d3b644e190dbaf3c5a24686da34e452228dbc81fb25"),  # calibration candidate-66
    ("edf297207c26b06a431bfc09215a6ce82302973a44d18ea916bf8ebc87b05daf", "1d8250ec1308aaa10aa9d8a5a51ee0c269c135575a360797fc25f210b61d8486"),  # calibration candidate-67
    ("1ece5d688c809b4692299fb2bd153df6e616e4297f08da7c3df2812fd791b88f", "9ceaefdf1af55f0c41c942edfb5d44d825f39d1c8190d6ac2c5a7a3e073a0144"),  # calibration candidate-68
    ("69dd71b0a8ece80b66b151f7cf4465fc5bba49e0b608fed78fb4b3b9d9438c71", "a812393efe3f040adf68d15f27ceb4d32e798af683de6959ddaba3e53fac912d"),  # calibration candidate-69
    ("e64430dbda346d1cdfb67c86ec873cdcbe244ef5938288d7c5418af273e4e79d", "2c0abadb27da015380fdd2599d11d00dcf5dd81ce3dfbb7e6833fbda4fd8d15b"),  # calibration candidate-70
    ("263dfe78af8099106133d05b9a7cdd346ea9549765c64b06f927a740dda5f629", "743dcf7e288c0d2ed5875689702302a3573f79b5b398ddb68e3ef1df20894da1"),  # calibration candidate-71
    ("3e157ac382caf54b9265d3a88c4a1f70acf978d18047de5b42c61330714653d7", "83577763112e8ba9ff0f96f378839f494cf98a668feb7bc0cded719baf90a092"),  # calibration candidate-72
    ("20c25cd42ee153b63a10bb9b9d92e1fb9f73a64e4ad0d53bea5e65ff87354546", "2f2c895ac4074df45b6b00cd48e200582be54635b817fc090f7e969739f38924"),  # calibration candidate-73
    ("dfdc23f4999fb4b25200ec717e69d8bb4f1cd3399e45badc2143fcca8a0664db", "15538a36ac6f10e786265639c4129c7a0dbaed9a7a33b4598228ef4bfa265a24"),  # calibration candidate-74
    ("b1177a11c79603e1d6018e766f78a7a3814dec32fa868dce962b8ce7bf0d38f5", "7f958ef7410f6a4a675f103c4d3fb48875128a231c7ae330bc59892a258e9a67"),  # calibration candidate-75
    ("c5661423473b5c349954fa592b395ec13a25c3512f3d06b86bc57b4bf9a0927f", "baa4fe9be059dd465649fcbbc503605199936bf98e9f090a613bdb676d55dfa8"),  # calibration candidate-76
    ("4e94b8dedfc2b88bc7a4f24d01313f3df9135f38857c48d3d9cb78bd4d272457", "ce7a1bf7fcc4db60a94805ef8dd6979285502515d820af1e5468703aa30ed493"),  # calibration candidate-77
    ("26f8c9baad667fdb7490d2493686629d65a9e6e853d39ea456306b018f74cc9c", "71626bc454e74825e67898f57fed81ba5f3bea58987bf942ed5d5ba09dfcf574"),  # calibration candidate-78
    ("d522d6e03d88c8f9b383e9e4b24eb0a9a7147f13418cf90f4d80e18422207a4e", "44ff712c80420ba00c48c9a53b14735c83dca01193076563fbaf6f6fff8ea80b"),  # calibration candidate-79
    ("28bc089da884eb53c78d2b3efee2551b48345255f7978f458e791649b972e46e", "a1419749461330aec3de09d933cf4052bc052e535159727cecd4f6634bdeefb6"),  # calibration candidate-80
    ("ea241a37cdef6853c07b8cfe8f72038122962d8d9f2a500084ce13cc9e71528a", "13409c495418626ea978bacc1f58ea5a8097afa9059e18c296fb2dbd169e8d72"),  # calibration candidate-81
    ("216e93d207059afd29bac0b6554347ba1533e6d64a805abbc21008bc74215550", "a4bffb652b9ce823245786f3e4ba926aea72c6aa8ab522e306cd32d936848bd5"),  # calibration candidate-82
    ("109b35f1e128cb6f795ce3c7003d3d90b43d1c67c996186a14f08db7323cae67", "ea7b175604904e031abf860190a49a66528f5288ab62ae776cd516c16da497a3"),  # calibration candidate-83
    ("a85e02f781d1f3582489306f3065b123ae565e386123ccf6346a17775fb881c9", "f9edb3b162b727762279028dc27d020a2f815f1c37d336446f534c56d8f0253e"),  # calibration candidate-84
    ("ee78daf4e99db82be73c3fc35dec5d2f06fac17e508e10ac537bd4be517e4137", "079f615d1f65dba392b318a8038780fbb94ceedf3f79458921e87dad8b66ca78"),  # calibration candidate-85
    ("93bf5c41578ec1849fe5bd9e7927acce412693adb12eb26c29d3cc9b03ea96c4", "c3081d1189222c20378d4b005560b3b9d0a522dc205ccd1f7356bd5f5bbf33f9"),  # calibration candidate-86
    ("e425fc00be153eac08dc9bd4eff4f63a4d07f5a4669a243125131e28a159540c", "b940b54ca5a73c8b22be45ce64e7ce275d37dc99063e6b72b531a8200aec07ee"),  # calibration candidate-87
    ("a69d35811a6df2728c4a32b2b2d7647201350fcebbe4dd05a4e1be4853a47ecd", "b80d64b5bf873ad563413151c8180fc197770654e6a49b0ec21fa2eb05f9f08d"),  # calibration candidate-88
    ("adcf6f13056e6f59f5918b5bae70b1a6f5e668dbd22a90c3281f5692a6662026", "0519447913eff7b74c10e808871bfb0b3390cde475468247a456c0039d5b8da7"),  # calibration candidate-89
    ("59db5e76a91f4497c74b7fae35b7b88f25a3e59727567abaab5657d62e9a50f0", "811111eb315bad24d13deffe653244bd44c0222e6b46bd8a5ec1913006d22dbe"),  # calibration candidate-90
    ("57435d724fe85d9ada2a4a56086dae7060ca92038ed7f141a285725ea7f129de", "ea0c353f1ced133f5312bdb4da2c328229e14de4f192ea4b39f334bcdf78fd4c"),  # calibration candidate-91
    ("7f1a96e31637502493e6cc77323f967053e58e55dc18ec163ae72a0c987c77cb", "f8e22121abbc6ef0a96aa7f376007a064fd0db1b3cd3b1da31e7ae1e49df7bfa"),  # calibration candidate-92
    ("157b84b53d6fd23e19a901ddc2bbda366b43433a2d0c42c010344e8d14d948b7", "1362764ed49786faaf6c199b62fc32784fa4cab8c0b92490bd51561d17754c81"),  # calibration candidate-93
    ("156748602e949cd6ae0880e0b13fb550025e17299ebc8a5acfb15f94cfefbf1a", "76921562eae755abfa5baa87092168204bc8456cae4a67ac75fc148d3f12dfd0"),  # calibration candidate-94
    ("284a1a1a26062fdafae4252438e0b314bfe2add3297a2c53af127f705c464c48", "577db20d052746013d84f6a175b08eb011055f2ba57f5d5d3666305cb503febd"),  # calibration candidate-95
    ("0bfd31c0d38ecde26bf448398591c02a7a747062ec89fa9ed41c9be53ef3f696", "4dd2342c6ce6417fd675b8682c375439d3aa898dd72b403aace34323292ac7df"),  # calibration candidate-96
    ("61748861658f49480a9f71b959f2cbd0b94766270635a2b437c17ecbd25482c0", "55b0fedac7e8e566403ad45574e6688bbe93f93d62be63a187b3a60d29b14299"),  # calibration candidate-97
    ("37bceff05cb82250af7013509c721a758763bc023b68e7ae91e42e0bbef619f1", "c2f3250572ddba6ef948043aae452cf453f12c784fbb83841a0bfdf7ed5d48cf"),  # calibration candidate-98
    ("93bf706254c31cb7ccf9f24eb2105a540cfe9251be9377adfd26005df2f2deb3", "a51ccde568887634ac890dc3602eaa46f965203f90c55b9f9815be532db79b65"),  # calibration candidate-99
    ("6b0d9383e922721ba11acf8c0b281c6176ab3db8b095229ae50899ef285c009b", "de10ad1f73209834d79cfe32bede76dfd26735ad356a5347c318b0ca603621f9"),  # calibration candidate-100
)

#: Declared identity → the digests the same controller was recorded under before.
RECORDED_AS: dict[str, tuple[str, ...]] = {}
for _new, _old in _PAIRS:
    RECORDED_AS[_new] = (*RECORDED_AS.get(_new, ()), _old)


def legacy_random_action(factory: Any) -> tuple[str, ...]:
    """The digest a ``gym:`` domain's ``random`` was recorded under: the ``repr`` of its factory
    when the class lived in ``clearance.domains.gym_env`` (its space and bounds, so one per
    environment: no table can list them)."""
    from clearance.domains.random_action import RandomAction

    if not isinstance(factory, functools.partial) or factory.func is not RandomAction or len(factory.args) != 3 \
            or factory.keywords:
        return ()
    args = ", ".join(repr(a) for a in factory.args)
    return (sha256_text(f"functools.partial(<class 'clearance.domains.gym_env.RandomAction'>, {args})"),)
